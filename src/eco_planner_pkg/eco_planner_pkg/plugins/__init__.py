"""The bundled planner plugins (registered in setup.py under 'eco_planner.planners')."""
