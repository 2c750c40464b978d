# A histogram over a take's windows: len(bin_edges) == len(counts) + 1.
string name          # e.g. "discarded_fraction", "range/wrist/x", "std/thumb/y"
string unit          # "1" for fractions, "m" for lengths, "deg" for angles
float64[] bin_edges
uint32[] counts
