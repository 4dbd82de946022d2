"""What a run writes and shows: the report's files, the console's summary, the figures."""
