"""Recording and footage I/O: MCAP recorder and reader, replay, export, video, real footage."""
