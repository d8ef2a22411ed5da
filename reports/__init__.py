"""logbalance.reports."""
