"""Wire contracts of the REST API (pydantic), one module per resource, shared by the backend and
its clients (the dashboard's types mirror them; the trainer imports them)."""
