"""`slam prepare`: the sources a sequence is made from and their options (sources.py) and
the command's workflow (prepare.py)."""
