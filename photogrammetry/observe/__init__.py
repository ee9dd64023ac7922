"""Library logic of the observe stage: cross-view association and its one-person tests."""
