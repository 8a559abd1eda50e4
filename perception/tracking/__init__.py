"""tracking (see the README's Architecture section)."""
