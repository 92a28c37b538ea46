"""Reports rendered on the server: the job's flatness report as PDF (reportlab) with its deviation
map (matplotlib)."""
