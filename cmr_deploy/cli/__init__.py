"""Console scripts, one module per command: each parses its options, builds one config and calls one
function of its wing (mjlab's scripts/train.py shape). Bad input ends in one line on stderr and exit
code 2, never a traceback (`common`). Importing this package imports nothing heavy."""
