"""The GUI's panels, one module each; every panel edits the task only
through :meth:`app.state.AppState.edit`."""
