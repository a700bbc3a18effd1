"""Experiments: one spec per paper result, the 5×50 protocol, reports and figures."""
