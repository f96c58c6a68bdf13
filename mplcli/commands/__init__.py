"""Click commands, one module each (see :data:`mplcli.cli.COMMANDS`)."""
