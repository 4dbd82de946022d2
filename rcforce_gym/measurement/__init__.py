"""Measurement: one metrics module (the headline among its metrics), the statistics over episodes, the paper's claims."""
