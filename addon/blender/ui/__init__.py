"""Panels, operators and the Compare-with-Cycles tool: what the user sees and presses."""
