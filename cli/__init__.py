"""footms command line (click layer only: parse arguments, call footms)."""
