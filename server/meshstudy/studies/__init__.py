"""Study definitions: the config schema, stimulus generation and per-participant playlists."""
