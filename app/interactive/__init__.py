"""The interactive part (section 7.3): the session, the scripted player and the play server with its page."""
