"""What goes in and out of the pipeline: frame sources, files and their contracts."""
