"""ONI Lab backend: REST API, SQL store and run scheduler."""

__version__ = "0.1.0"
