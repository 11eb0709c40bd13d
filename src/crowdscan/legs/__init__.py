"""The "legs" detectors ([C] §4): accumulated distribution and the clustering baseline."""

from crowdscan.legs.accumulation import AccumulationParams, Accumulator
from crowdscan.legs.clustering import ClusteringParams, cluster_points

__all__ = ["AccumulationParams", "Accumulator", "ClusteringParams", "cluster_points"]
