"""The job runner's domain error (the routes map it to 409)."""


class JobError(ValueError):
    """A request the job's state does not allow (mapped to 409 by the routes)."""
