"""The benchmark's definition: its scenarios, the protocol's splits and seeds, the distributions they draw from."""
