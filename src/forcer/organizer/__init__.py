"""Experiments, results and reports."""
