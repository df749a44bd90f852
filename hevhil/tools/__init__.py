"""The `hevhil` subcommands, one module or package each (`hevhil.cli` lists them). The top layer:
a tool may import anything below it, and nothing below imports a tool."""
