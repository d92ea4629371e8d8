"""The command-line layer: one thin module per verb; it parses arguments and calls the library."""
