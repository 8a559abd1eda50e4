"""distance (see the README's Architecture section)."""
