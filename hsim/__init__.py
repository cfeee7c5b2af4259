"""hsim: event-driven hard-sphere collision simulator."""
__version__ = "0.1.0"
