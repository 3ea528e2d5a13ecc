"""Interaction data: the in-memory schema, the Zarr store, validation and collection."""
