"""logbalance.studies."""
