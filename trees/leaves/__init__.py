"""The tree's leaves: thin wrappers that start device work, poll it, cancel it."""
