"""Tests of the table-top world (Chapter 7)."""
