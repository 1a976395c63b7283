"""Reports: stats results as HTML (with figures), CSV and JSON."""
