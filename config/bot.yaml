# SPEER bot as launched (BotParams).
mass_kg: 1.0     # paper: 1 kg sphere including the loaded Estes D12
radius_m: 0.04   # Al-6061 sphere, radius 4 cm (paper BOM)
