from mplcli.cli import main

main()
