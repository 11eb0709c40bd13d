"""Multi-person tracking ([C] §6): Kalman filters, coherency likelihood, association, management."""
