//! ABB robot drivers: RAPID socket client, Externally Guided Motion client, virtual controller.
