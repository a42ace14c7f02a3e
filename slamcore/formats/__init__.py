"""File formats, each as a read/write pair: images and 16-bit depth, trajectories, PLY."""
