"""The `loomlab` command line: one module per subcommand."""
