"""Online learning algorithms (explicit state: init / update)."""
