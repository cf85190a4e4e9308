"""Click commands by area; ``labeltool.cli`` assembles them into the ``labeltool`` group."""
