"""The rewards' network parts: per-modality encoders, fusion, the incongruity losses, layers and running statistics."""
