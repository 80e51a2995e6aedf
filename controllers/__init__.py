"""Controller roles and their implementations."""
