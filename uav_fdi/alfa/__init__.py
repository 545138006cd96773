"""ALFA real flights: reader, identification, intended commands, diagnosis."""
