"""ALFA real flights (issue 15): reader, identification, intended commands, diagnosis."""
