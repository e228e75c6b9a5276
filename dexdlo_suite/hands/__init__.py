"""Hand entities."""
