# Ground link (speer_bot/link on the bot, ground_link_node on the launcher): UDP over LTE.
# Both ends sign with one shared HMAC-SHA256 key (>= 32 bytes, hex) read from key_file.
#   SIM / TESTS: keys/sim_test_link.key (relative to this config dir) is a TEST key committed to
#                the repository; the nodes report "TEST key (sim only)" on /diagnostics.
#   FLIGHT:      key_file: /etc/speer/link.key, outside the repository, mode 0600 (a flight key
#                readable by group or others is refused at start). Generate with
#                `python3 -c "import secrets; print(secrets.token_hex(32))" > /etc/speer/link.key`
#                and copy the same file to the bot and the launcher.
key_file: keys/sim_test_link.key
ground_port: 47000      # launcher UDP port (ground_link_node bind_port; its default 0 = any free
                        # port also works: the bot follows the launcher's signed hello)
bot_port: 47001         # bot UDP port
