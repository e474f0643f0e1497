"""Test helpers: an exact renderer of tabletop scenes and the script for the sample frames."""
