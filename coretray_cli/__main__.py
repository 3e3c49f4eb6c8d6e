from coretray_cli.cli import main

main()
