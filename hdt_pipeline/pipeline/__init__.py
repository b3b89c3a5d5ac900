"""The pipeline: pipeline files, stage caching, the demo and its report."""
