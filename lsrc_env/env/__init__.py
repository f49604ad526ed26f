"""The scout-rover world (core state and step) behind the PettingZoo and Gymnasium views."""
