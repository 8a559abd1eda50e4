"""payload (see the README's Architecture section)."""
