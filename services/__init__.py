"""phasmid's processes, one folder each: sim -> legs -> patterns -> control, and back."""
