class FootmsInputError(ValueError):
    """Bad input: the message names the file, the item and the fix."""
