"""(role: see README Architecture)"""
