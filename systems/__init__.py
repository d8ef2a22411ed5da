"""logbalance.systems."""
