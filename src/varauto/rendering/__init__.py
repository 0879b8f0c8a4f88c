"""rendering: JSON-able scenes and their matplotlib renderer."""
