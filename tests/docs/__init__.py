"""The README and the reference pages under docs/: links, anchors and coverage of the code."""
