"""Importers that convert external occupancy data sets to .occseq files."""
