"""Frozen copies of the model code at ea3111e: the oracle of the model pipeline (issue 25)."""
