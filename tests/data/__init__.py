"""Tests of the interaction data set (store, collection, check)."""
